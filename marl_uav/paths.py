"""Where the package's files are, without importing torch (the command line's ``--help`` and
its checks run before anything heavy is imported)."""

from __future__ import annotations

from pathlib import Path


def conf_dir() -> Path:
    """The Hydra config folder: the checkout's ``conf/``, else the wheel's ``marl_uav/conf``.

    A checkout (run in place or installed editable) edits ``conf/`` directly; a regular
    ``pip install`` of the wheel has only the copy the wheel carries (see pyproject.toml).
    """
    package = Path(__file__).resolve().parent
    checkout = package.parent / "conf"
    # pyproject.toml as well: site-packages/conf of some other distribution is not ours.
    if (checkout / "config.yaml").is_file() and (package.parent / "pyproject.toml").is_file():
        return checkout
    packaged = package / "conf"
    if (packaged / "config.yaml").is_file():
        return packaged
    raise FileNotFoundError(
        f"marl_uav found no config folder: neither {checkout} (a checkout) nor {packaged} "
        "(an installed wheel); reinstall the package (pip install marl-uav, or pip install -e . "
        "from a checkout)"
    )

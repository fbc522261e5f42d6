"""Where the bundled configuration lives: the source tree's ``config/``, or, for an installed
package, ``share/pgbox_sim/config`` found through the ament index."""
from pathlib import Path

SOURCE_TREE = Path(__file__).resolve().parents[2]  # pgbox_sim/model/ -> the checkout
PACKAGE = "pgbox_sim"


def config_path(*parts):
    """Path of a bundled configuration file, e.g. ``config_path("demo.yaml")``.

    Parameters
    ----------
    *parts : str
        Path components below ``config/``.

    Returns
    -------
    Path
        The source tree's file where it exists, else the installed one; where neither is
        found, the source tree's path (so that the error names a plausible file).
    """
    source = SOURCE_TREE.joinpath("config", *parts)
    if source.exists():
        return source
    try:  # an installed package (colcon, a full ROS install): its share directory
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory(PACKAGE)).joinpath("config", *parts)
    except Exception:  # noqa: BLE001 - no ament index outside ROS: the source path
        return source
    return installed if installed.exists() else source

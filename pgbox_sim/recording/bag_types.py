"""The message types of the bags: ROS 2 Jazzy's and pgbox_msgs', for the rosbags library
(the reader, the recorder and the repair share it)."""
import functools
from pathlib import Path

from ..model.config_files import SOURCE_TREE

MSG_PACKAGE = "pgbox_msgs"
SOURCE_MSG_DIR = SOURCE_TREE / "msg_defs" / "msg"


def msg_dir():
    """Directory of the pgbox_msgs .msg files: the installed package share, else the source."""
    try:
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory(MSG_PACKAGE)) / "msg"
        if installed.is_dir():
            return installed
    except Exception:  # noqa: BLE001 - not installed / no ament index: use the source tree
        pass
    return SOURCE_MSG_DIR


@functools.lru_cache(maxsize=None)
def _message_types():
    """The pgbox_msgs definitions parsed by rosbags (once a process: a bench run opens a
    typestore for each case's bag)."""
    from rosbags.typesys import get_types_from_msg
    types = {}
    for path in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{MSG_PACKAGE}/msg/{path.stem}"))
    return types


def typestore():
    """A rosbags typestore of ROS 2 Jazzy plus the pgbox_msgs messages (a new one each
    call: a reader registers a bag's own definitions into it)."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(dict(_message_types()))
    return store

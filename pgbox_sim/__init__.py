"""pgbox_sim: real-time simulation of planetary automatic transmissions for controller testing over ROS 2."""
from . import _moved

_moved.install()   # the import paths of the release before, for one release (docs/moved.md)

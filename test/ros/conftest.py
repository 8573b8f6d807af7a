"""The ROS tests' own participants (:class:`peers.Peer`, graph watches) get the Fast DDS profile
of the nodes they start (``loop_env``), set before this process creates its first one."""

import os

from tde_control.nodes.demo import FAST_DDS_PROFILE_VARIABLES, loop_env

os.environ.update({k: v for k, v in loop_env().items() if k in FAST_DDS_PROFILE_VARIABLES})

"""/tf's type is ROS 2 Jazzy's own tf2_msgs/msg/TFMessage, whoever built it (docs/tf2_msgs.md).

The PyPI wheels lack tf2_msgs; the workspace's ``src/tf2_msgs`` holds upstream's definition
and ``scripts/setup.sh`` builds it only when the environment has none. Its RIHS01 type hash
must then be upstream's, or a full ROS 2 install's tools would see another type on /tf and
in our bags: the hash of the generated type (the ``.json`` rosidl wrote beside the
interface, which rosbag2 and our bags carry) equals the hash rosidl computes here from
upstream's definition and this environment's geometry_msgs.
"""
import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from cr_bag.schema import type_description_hash
import pytest

#: tf2_msgs/msg/TFMessage.msg of ros2/geometry2, branch jazzy (its only line).
UPSTREAM_DEFINITION = 'geometry_msgs/TransformStamped[] transforms\n'
SRC = Path(__file__).resolve().parents[2]


def rosidl_hash(tmp: Path) -> str:
    """The RIHS01 hash of UPSTREAM_DEFINITION as rosidl's generators compute it."""
    from rosidl_adapter.msg import convert_msg_to_idl
    from rosidl_generator_type_description import generate_type_hash

    package = tmp / 'tf2_msgs'
    (package / 'msg').mkdir(parents=True)
    (package / 'msg' / 'TFMessage.msg').write_text(UPSTREAM_DEFINITION)
    idl_dir = tmp / 'idl'
    convert_msg_to_idl(package, 'tf2_msgs', Path('msg/TFMessage.msg'), idl_dir / 'msg')
    out = tmp / 'out'
    arguments = tmp / 'arguments.json'
    arguments.write_text(json.dumps({
        'package_name': 'tf2_msgs', 'output_dir': str(out),
        'idl_tuples': [f'{idl_dir}:msg/TFMessage.idl'],
        'include_paths': [f'{p}:{get_package_share_directory(p)}'
                          for p in ('geometry_msgs', 'std_msgs', 'builtin_interfaces')]}))
    (generated,) = generate_type_hash(str(arguments))
    hashes = json.loads(Path(generated).read_text())['type_hashes']
    return next(h['hash_string'] for h in hashes if h['type_name'] == 'tf2_msgs/msg/TFMessage')


def test_the_workspace_copy_is_upstreams_definition():
    text = (SRC / 'tf2_msgs' / 'msg' / 'TFMessage.msg').read_text()
    assert text == UPSTREAM_DEFINITION


def test_the_type_hash_of_tf_is_upstreams(tmp_path):
    pytest.importorskip('tf2_msgs.msg')
    expected = rosidl_hash(tmp_path)
    assert expected.startswith('RIHS01_')
    assert type_description_hash('tf2_msgs/msg/TFMessage') == expected

"""Independent CDR encoder for fastrod's wire test: reads messages as JSON lines
({"type": "geometry_msgs/msg/PoseStamped", "message": {...}}), builds each with rosbags'
own message classes and prints its CDR bytes (rosbags' serialize_cdr, little endian,
with the 4-byte encapsulation header) as one hex line each.

Prints a line starting with SKIP and exits 0 when rosbags or NumPy is missing."""

import json
import sys

try:
    import numpy as np
    from rosbags.interfaces import Nodetype
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
except ImportError as e:  # an optional cross-check
    print(f"SKIP: {e} (pip install rosbags)")
    sys.exit(0)

VICON = """float32 x_trans
float32 y_trans
float32 z_trans
float32 x_rot
float32 y_rot
float32 z_rot
float32 w
string segment_name
string subject_name
int32 frame_number
string translation_type
"""

DTYPES = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int32": np.int32,
          "uint32": np.uint32, "int8": np.int8, "bool": np.bool_}


def build(ts, typename, value):
    _, fields = ts.fielddefs[typename]
    kwargs = {}
    for name, (nodetype, desc) in fields:
        v = value[name]
        if nodetype == Nodetype.NAME:
            kwargs[name] = build(ts, desc, v)
        elif nodetype == Nodetype.BASE:
            kwargs[name] = v
        else:  # a sequence or array
            (sub_type, sub_desc), _ = desc
            if sub_type == Nodetype.NAME:
                kwargs[name] = [build(ts, sub_desc, x) for x in v]
            elif sub_desc[0] == "string":
                kwargs[name] = list(v)
            else:
                kwargs[name] = np.array(v, dtype=DTYPES[sub_desc[0]])
    return ts.types[typename](**kwargs)


def main():
    store = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}[sys.argv[1]]
    ts = get_typestore(store)
    types = get_types_from_msg(VICON, "vicon_receiver/msg/Position")
    types.update(get_types_from_msg("std_msgs/Header header\n" + VICON, "vicon_receiver/msg/PositionStamped"))
    ts.register(types)
    for line in sys.stdin:
        item = json.loads(line)
        message = build(ts, item["type"], item["message"])
        print(bytes(ts.serialize_cdr(message, item["type"])).hex())


main()

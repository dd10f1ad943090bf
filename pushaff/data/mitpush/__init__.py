"""Real pushes of the MIT Push Dataset: `read_push(path, mit_shapes())` -> `RealPush`
(the streams on one clock, checked against the file name), `read_pushes(dir, shapes)` ->
(pushes, [(file, reason)] of the files refused). docs/results/real_pushes.md."""

from pushaff.data.mitpush.objects import CURVED, OBJECT_SET, mit_shapes, named_contact
from pushaff.data.mitpush.reader import (
    TIP_RADIUS,
    PushName,
    ReaderConfig,
    RealPush,
    RealPushError,
    parse_name,
    push_files,
    read_push,
    read_pushes,
    read_streams,
)

__all__ = ["CURVED", "OBJECT_SET", "TIP_RADIUS", "PushName", "ReaderConfig", "RealPush",
           "RealPushError", "mit_shapes", "named_contact", "parse_name", "push_files",
           "read_push", "read_pushes", "read_streams"]

"""MCAP episode logs: record one episode per file, read it back as typed steps.

Written with Foxglove's SDK (`foxglove-sdk`): images, calibration, transforms and the 3D
scene are its built-in protobuf messages, everything else JSON-schema messages under
`/pushaff/...`; read back with the `mcap` package (protobuf decoded from the schema each
file carries). The same messages can go live to the Foxglove app through the SDK's
WebSocket server (`LiveView`, `viz=live`). Log time is rig time in nanoseconds and never
decreases. The writer flushes a chunk every `flush_every` messages, and a file left by a
crash is read as far as it was written (`Episode.complete` is then False).

Topics (schema):
    /camera/rgb          foxglove.RawImage          rgb8
    /camera/depth        foxglove.RawImage          32FC1 metres, or 16UC1 millimetres
    /camera/mask         foxglove.RawImage          mono8 (0/255), ground-truth mask
    /camera/calibration  foxglove.CameraCalibration
    /camera/push/rgb, /camera/push/depth  foxglove.RawImage  frames taken during a push
    /tf                  foxglove.FrameTransforms   world -> object, goal, pusher, camera
    /scene               foxglove.SceneUpdate       object (truth), estimate, goal, pusher
    /scene/plan          foxglove.SceneUpdate       contact candidates + scores, chosen push
    /pushaff/metadata    pushaff.EpisodeMetadata    metadata dict, object outline, goal
    /pushaff/observation pushaff.Observation        ground-truth pose, pusher, exact K and T,
                                                    the pose sensor's reading
    /pushaff/push_frame  pushaff.PushFrame          time, yaw offset, K, T of a push frame
    /pushaff/estimate    pushaff.StateEstimate      mean (px,py,theta,cx,cy,l,mu), covariance
    /pushaff/plan        pushaff.Plan
    /pushaff/action      pushaff.PushResult
    /pushaff/metrics     pushaff.Metrics
    /pushaff/summary     pushaff.EpisodeSummary
    /replay/...          the re-estimates, plans and metrics of `evaluation.replay`

The /pushaff messages fit Foxglove's JSON-schema parser, which takes no arrays of arrays:
matrices are flat row-major lists (like CameraCalibration.K), point lists are [{x, y}],
and non-finite numbers are null (JSON has no NaN). Candidate scores are costs (eq. 1, lower
is better); the scene draws the best candidate green.

`camera_T_world` is the camera pose in the world in the optical convention Foxglove expects
(+x right, +y down, +z forward).

CLI: `python -m pushaff.logs <file.mcap>` prints topics, counts, duration and metadata.
"""

from pushaff.logs.reader import (  # noqa: F401
    MCAP_MAGIC,
    CorruptLogError,
    Episode,
    Estimate,
    PlanRecord,
    Record,
    Step,
    check_head,
    read_episode,
    read_records,
)
from pushaff.logs.recorder import (  # noqa: F401
    LIVE_VIEWS,
    EpisodeRecorder,
    LiveView,
    recorder_options,
)
from pushaff.logs.schema import (  # noqa: F401
    FORMAT_VERSION,
    FOXGLOVE,
    PUSHER_DIAMETER,
    READABLE_VERSIONS,
    REPLAY_COLOR,
    SCHEMAS,
    STATE_NAMES,
    TOPICS,
    WORLD,
    depth_image,
    image_bytes,
    topic_schema,
)

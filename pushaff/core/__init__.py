"""What every subsystem uses: errors and their one-line messages, SE(2) geometry, the
entry-point wrapper, the output lock, thread limits and the project's paths (`figures`
holds the figure helper, imported where plots are drawn)."""

from pushaff.core.lazy import exports

_WHERE = {
    "cli": "entry",
    "hydra_entry": "entry",
    "ConfigError": "errors",
    "InputFileError": "errors",
    "MissingFileError": "errors",
    "UserError": "errors",
    "require": "errors",
    "pose_error": "geometry",
    "rotate": "geometry",
    "to_object": "geometry",
    "to_world": "geometry",
    "wrap": "geometry",
    "LockedError": "lock",
    "OutputLock": "lock",
    "PROJECT_ROOT": "paths",
    "SHARED_DATA": "paths",
    "resolve_path": "paths",
    "limit_threads": "threads",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)

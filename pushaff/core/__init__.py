"""What every subsystem uses: errors and their one-line messages, SE(2) geometry, the
entry-point wrapper, the output lock, thread limits and the project's paths (`figures`
holds the figure helper, imported where plots are drawn)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    entry: cli hydra_entry
    errors: ConfigError InputFileError MissingFileError UserError require
    geometry: pose_error rotate to_object to_world wrap
    lock: LockedError OutputLock
    paths: PROJECT_ROOT SHARED_DATA resolve_path
    threads: limit_threads
""")

"""pushaff: vision-based pushing through contact reasoning (docs/design.md)."""


def _register_resolvers() -> None:
    """Config resolvers any entry point may meet: `${novel_shapes:...}` (objects=novel,
    pushaff.objects.novel), registered here so that every config user has it, imported lazily."""
    try:
        from omegaconf import OmegaConf
    except ImportError:  # pragma: no cover (a dependency)
        return
    if not OmegaConf.has_resolver("novel_shapes"):
        def novel_shapes(node):
            from pushaff.objects.novel import resolve

            return resolve(node)

        OmegaConf.register_new_resolver("novel_shapes", novel_shapes)


_register_resolvers()

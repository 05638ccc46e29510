"""The path kinds, one module each.

A module here defines a :class:`~uuv_marl.paths.base.Path` subclass (it only builds the
packed segments) and registers a :class:`~uuv_marl.paths.registry.PathKind` holding that
class, its scenario-file spec (validators and defaults), its docs line, a minimal
example and the sampler of its random family for scenario distributions.  :func:`uuv_marl.paths.registry.path_kinds` imports every module of this package,
so a new kind needs no other edit: the scenario parser, :func:`~uuv_marl.paths.make_path`,
the docs' scenario-file reference and ``tests/test_path_registry.py`` pick it up.
"""

"""Frozen dataclasses that are JAX pytrees (the env's params and states, the agents' states). JAX is
imported only when a class is registered, so the harvest layer stays JAX-free."""

from __future__ import annotations

import dataclasses


def static_field(**kwargs):
    """A dataclass field that is static (part of the tree structure, not a leaf) in :func:`pytree_dataclass`."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


def pytree_dataclass(cls):
    """A frozen dataclass registered as a JAX pytree, with ``.replace(**changes)``.

    Fields are leaves unless declared with :func:`static_field`. Uses ``jax.tree_util.register_dataclass``
    (what ``flax.struct.dataclass`` provides, without the dependency).
    """
    import jax

    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    jax.tree_util.register_dataclass(
        cls, data_fields=[f.name for f in fields if not f.metadata.get("static")],
        meta_fields=[f.name for f in fields if f.metadata.get("static")])
    cls.replace = dataclasses.replace
    return cls

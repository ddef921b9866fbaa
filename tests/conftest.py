"""Shared fixtures: a sandbox of the method and controller registries (a test may register
toy entries or replace one; everything is restored afterwards)."""

import pytest

from ehservo.control import registry as creg
from ehservo.differentiators import registry as dreg


@pytest.fixture
def method_registry():
    """The differentiator registry module, its table restored after the test."""
    saved = dreg.METHODS.snapshot()
    yield dreg
    dreg.METHODS.restore(saved)


@pytest.fixture
def controller_registry():
    """The controller registry module, its table restored after the test."""
    saved = creg.CONTROLLERS.snapshot()
    yield creg
    creg.CONTROLLERS.restore(saved)


@pytest.fixture
def replace_method(method_registry):
    """``replace_method(name, cls)``: register ``cls`` under an existing method's name (same
    flags), for the duration of the test."""

    def _replace(name, cls):
        old = method_registry.unregister_method(name)
        return method_registry.register_method(
            old.name, cls, aliases=old.aliases, max_order=old.max_order, needs_L=old.needs_L,
            loop_kind=old.loop_kind, options=old.options, summary=old.summary,
            c_emitter=old.c_emitter)

    return _replace

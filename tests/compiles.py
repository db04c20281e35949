"""Which compilations a block of code caused: JAX's compile events, listened to."""

import contextlib

import jax.monitoring


@contextlib.contextmanager
def compile_events():
    """Yield a list that collects the names of the compile events JAX reports in the block."""
    events = []

    def listener(event, duration, **kwargs):
        if "compile" in event:
            events.append(event)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        yield events
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)

"""The Gibson API tests use the simulator tests' module-scoped app and store."""

from tests.service.sim.conftest import client, store  # noqa: F401

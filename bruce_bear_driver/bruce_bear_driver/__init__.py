"""BEAR actuator bus driver, its fake, and the sensing-board driver."""

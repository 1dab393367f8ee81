"""User control laws for the tests (loaded by the robot processes by module:function)."""

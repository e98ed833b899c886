"""Runtime pieces shared by the edge daemon and the robot endpoint (``gesture_teleop.common``).

It imports nothing else of this project, so both programs can use it without importing
each other (tests/unit/test_import_rules.py checks that).
"""

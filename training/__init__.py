"""Offline training of the gesture classifier (never imported by the running service).

Data sources with their people (``datasets``, ``sources``), honest re-posing and
synthesis (``repose``, ``synth``, ``handmodel``), detector-error augmentation
(``augment``), the training pipeline (``train``), leave-one-person-out evaluation
(``lopo``) and operator enrolment (``enrol``). See docs/GESTURES.md.
"""

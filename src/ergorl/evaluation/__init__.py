"""Evaluation stage: trained policies and RTO on fixed randomised initialisations, teacher-scored,
and the paper's Tables 1-3 (rules ``evaluation_initialisations``, ``evaluate_policy``, ``tables``)."""

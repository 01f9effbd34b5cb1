"""Perception in the navigation loop: features, tracking, registration, recognition, transfer,
observations."""

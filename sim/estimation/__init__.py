"""Localization sensor and the extended Kalman filter."""

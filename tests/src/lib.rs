//! Helpers for the end-to-end tests that start the real `vservo` processes.

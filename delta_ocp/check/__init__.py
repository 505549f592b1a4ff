"""The exact checker: limits, peaks, joint range, the one certificate, time scaling."""

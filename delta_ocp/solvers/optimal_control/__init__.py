"""The time-optimal control problem through the key points (see :mod:`.transcription`)."""

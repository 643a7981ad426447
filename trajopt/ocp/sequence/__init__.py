"""The contact-sequence OCP for any robot (phases, terms, transcription, solve, audit, replay)."""

"""The segment-time NLP for IPOPT: its CasADi build and the exchange loop that solves it."""

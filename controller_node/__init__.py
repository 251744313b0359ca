"""The action-space controller: action-space library, safety layer and the 1 kHz node."""

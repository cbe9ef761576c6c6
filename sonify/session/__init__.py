"""A session of several presets shared by live and scripted renders: slots (one preset each), the
mixer that cross-fades between them, and the conductor that applies remote actions and safety cues."""

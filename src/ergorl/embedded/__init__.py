"""The embedded stand-in data source: a format-faithful SMPL model and procedural construction
motions written as AMASS and BABEL files. Used only where config names no licensed data; it
writes through the data stage's own format writers, and no other stage imports it."""

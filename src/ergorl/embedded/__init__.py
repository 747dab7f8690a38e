"""The embedded stand-in data source: a format-faithful SMPL model and procedural construction
motions written as AMASS and BABEL files. Used only where config names no licensed data; it
writes through the data stage's own format writers, and no other stage imports it.

* SMPL model files: :mod:`.smpl_standin` (model dict, pickle writer) over
  :mod:`.standin_skeleton`, :mod:`.standin_shapes`, :mod:`.standin_surface`, :mod:`.standin_mesh`;
* motions: :mod:`.motions` (the activity registry, :func:`~.motions.generate_sequence`) over
  :mod:`.profiles`, :mod:`.schedule`, :mod:`.subject`, :mod:`.plan`, :mod:`.solver`, :mod:`.stance`,
  the activity families :mod:`.lifting`, :mod:`.reaching`, :mod:`.overhead`, :mod:`.gait`,
  :mod:`.walking`, :mod:`.distractors`, and the geometry in :mod:`.kinematics` and :mod:`.balance`;
* the dataset writer: :mod:`.dataset`.
"""

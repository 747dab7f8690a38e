"""The SMPL layer shared by every stage: the 24-joint skeleton, the body-motion record and
body-model loading through smplx. It imports nothing else of ergorl but ``errors``."""

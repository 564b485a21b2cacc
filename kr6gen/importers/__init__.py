"""Model-file producers: a URDF (urdf), a DH or modified-DH table (dh), the
structured chain both compile to (chain), warnings for implausible data of any
model (plausibility), and `kr6gen import` (cli)."""

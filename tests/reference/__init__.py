"""Independent numerical references for kr6gen's tests.

rnea           recursive Newton-Euler dynamics and chain kinematics (numpy only)
random_models  valid random model files with the KR 6 chain shape
"""

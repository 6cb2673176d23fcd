"""The thesis's chapter IV: its hardware numbers and the grid of its experiments."""

# The experiment grid.
TRAJ_SPEEDS = list(range(30, 65, 2))                       # table 4.6 / 4.8, cm/s
STEPS = [round(2.0 + 0.2 * k, 1) for k in range(11)]       # table 4.7, cm

# Thesis hardware numbers (chapter IV).
THESIS_LEG = {1: 0.90, 2: 1.80, 3: 2.65, 4: 3.55, 5: 4.50}                 # 4.1 actual cm
THESIS_DIST = {4: 36.2, 6: 57.4, 8: 77.5, 10: 98.3}                        # 4.2-4.5 cm
THESIS_SPEED = dict(zip(TRAJ_SPEEDS, [0.21, 0.23, 0.24, 0.24, 0.26, 0.24, 0.25, 0.27, 0.28,
                                      0.28, 0.28, 0.28, 0.27, 0.33, 0.32, 0.32, 0.33, 0.32]))
THESIS_STEP = dict(zip(STEPS, [0.22, 0.22, 0.23, 0.24, 0.26, 0.26, 0.26, 0.27, 0.26, 0.28, 0.28]))
THESIS_HEADING = dict(zip(TRAJ_SPEEDS, [3, 5, 11, 15, 19, 19, 10, 17, 16, 12, 13, 8, 13, 4, 11,
                                        12, 2, 10]))                        # 4.8, deg left
THESIS_POSE = {
    "yaw": dict(zip(range(-20, 21, 4), [-19.12, -15.00, -11.34, -7.65, -3.75, 0.00, 3.80, 7.72,
                                        11.60, 15.60, 19.37])),
    "pitch": dict(zip(range(-8, 9, 2), [-6.41, -5.20, -3.87, -1.79, 0.00, 1.44, 3.01, 5.17, 6.11])),
    "roll": dict(zip(range(-8, 9, 2), [-7.40, -5.30, -3.20, -1.50, 0.00, 1.33, 3.20, 5.20, 7.20])),
}
THESIS_POSE_MEAN = {"yaw": 0.46, "pitch": 0.78, "roll": 0.63}

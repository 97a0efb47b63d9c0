"""sadp ↔ LeRobot v3.0 datasets, through LeRobot's own `LeRobotDataset` (the `lerobot-dataset`
package): `sadp-lerobot export` writes a training set as a dataset, `sadp-lerobot read` turns a
dataset into the intermediate `sadp-tui import lerobot` records as episodes (docs/FORMATS.md,
"LeRobot export and import"). Runs in .venv-lerobot, never in the main .venv."""

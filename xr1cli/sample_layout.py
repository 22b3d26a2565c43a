"""The layout of a training sample that the data windows, the models and their presets share.

The defaults of the paper and its reference implementation (docs/stage1.md). A checkpoint stores the values it was
trained with (model config, ``data.window``), so changing a default here never changes how a checkpoint loads.
"""

CHUNK = 50  # actions per chunk: the motion encoder's input and the policy's prediction
MAX_DIM = 32  # state and action vectors are zero-padded to this many dims (with masks), every embodiment alike
MAX_CAMERAS = 3  # camera slots per sample (external cameras first, then wrist cameras)

SIM_FPS = 20.0  # the frame rate of every robot here (robots/*/robot.toml control_hz) [Hz]
# The time between the two frames the vision branch compares (o_t, o_{t+h}) [s]. The reference counts 50 frames
# for robot episodes and 25 for human video whatever their rate; these are those gaps at SIM_FPS, and episodes at
# other rates get the same time rather than the same frame count.
FRAME_GAP_S = 50 / SIM_FPS
HUMAN_FRAME_GAP_S = 25 / SIM_FPS

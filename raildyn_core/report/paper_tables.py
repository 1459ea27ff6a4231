"""The paper's Tables 3 and 4 (maximum carbody lateral accelerations, m/s^2), as printed.

Rows: (speed km/h, excitation frequency Hz, printed wavelength m, amplitude mm,
linear (centre, front, rear), non-linear (centre, front, rear)). Misprints
(docs/readings.md#tables-3-and-4-misprints) are marked in MISPRINTS and not used as acceptance values.
"""

from raildyn_core.post.timeseries import POINTS  # the tables' three columns, in this order

__all__ = ["LAST_DIGIT", "MISPRINTS", "POINTS", "TABLE_ROWS"]

TABLE_ROWS = (
    (100, 0.46, 60.98, 1.0, (0.0205, 0.0100, 0.0317), (0.0207, 0.0101, 0.0319)),
    (100, 0.46, 60.98, 0.5, (0.0103, 0.0050, 0.0159), (0.0104, 0.0050, 0.0160)),
    (100, 0.46, 60.98, 0.1, (0.0021, 0.0009, 0.0032), (0.0021, 0.0010, 0.0032)),
    (100, 0.78, 35.61, 1.0, (0.0222, 0.1347, 0.1377), (0.0221, 0.1367, 0.1395)),
    (100, 0.78, 35.61, 0.5, (0.0011, 0.0674, 0.0688), (0.0011, 0.0683, 0.0697)),
    (100, 0.78, 35.61, 0.1, (0.0002, 0.0135, 0.0138), (0.0002, 0.0137, 0.0139)),
    (100, 1.21, 22.93, 0.5, (0.0819, 0.0668, 0.0971), (0.0820, 0.0669, 0.0972)),
    (100, 1.21, 22.93, 0.1, (0.0164, 0.0134, 0.0194), (0.0164, 0.0134, 0.0194)),
    (200, 0.46, 120.77, 1.0, (0.0310, 0.0251, 0.0370), (0.0310, 0.0250, 0.0370)),
    (200, 0.46, 120.77, 0.5, (0.0155, 0.0125, 0.0185), (0.0155, 0.0125, 0.0185)),
    (200, 0.46, 120.77, 0.1, (0.0031, 0.0025, 0.0037), (0.0031, 0.0025, 0.0037)),
    (200, 0.78, 71.22, 0.5, (0.0068, 0.0502, 0.0376), (0.0068, 0.0505, 0.0378)),
    (200, 0.78, 71.22, 0.1, (0.0014, 0.0100, 0.0075), (0.0014, 0.0101, 0.0076)),
    (200, 1.21, 45.91, 0.5, (0.0196, 0.0433, 0.0168), (0.0199, 0.0438, 0.0168)),
    (200, 1.21, 45.91, 0.1, (0.0039, 0.0087, 0.0014), (0.0040, 0.0088, 0.0014)),
)

#: (speed, frequency, amplitude, point) of printed cells that contradict the table's own linearity:
#: Table 3 0.78 Hz 1 mm centre (0.0222 where 0.5 and 0.1 mm give 0.0022) in both model columns, and
#: Table 4 1.21 Hz 0.5 mm rear (0.0168 where 0.1 mm gives 0.0014, i.e. about 0.0070).
MISPRINTS = {(100, 0.78, 1.0, "centre"), (200, 1.21, 0.5, "rear")}

#: The tables print four decimals: the unit of the last printed digit, m/s^2.
LAST_DIGIT = 0.0001

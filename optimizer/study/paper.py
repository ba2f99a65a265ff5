"""The published Tables 1-3 of the source paper, as printed.

Values are the passenger seat's acceleration (m/s^2, max and r.m.s.) and
displacement (m, max and r.m.s.) for the minimum, nominal and maximum of one
varied parameter, at 40 km/h for 4 s on a random road the paper does not
define. They are copied from the paper's text, not fitted to anything.
"""
from __future__ import annotations

#: Columns of the paper's tables, as the flattened metrics they correspond to.
COLUMNS = ("seat_acc_max", "seat_acc_rms", "seat_disp_max", "seat_disp_rms")

#: Table number, title and rows (Min, Nominal, Max) per varied parameter.
TABLES: dict[str, dict] = {
    "ms": {"table": 1, "title": "Sprung mass variation for acceleration and displacement",
           "values": (275.0, 325.0, 375.0),
           "rows": {"Min": (0.8275, 0.5595, 0.8275, 0.5595),
                    "Nominal": (0.7122, 0.4893, 0.7122, 0.4893),
                    "Max": (0.8990, 0.5999, 0.8990, 0.5999)}},
    "b2": {"table": 2, "title": "Damper variation for acceleration and displacement",
           "values": (1300.0, 1550.0, 1800.0),
           "rows": {"Min": (0.8896, 0.6005, 0.0059, 0.0019),
                    "Nominal": (0.9842, 0.6573, 0.0060, 0.0020),
                    "Max": (1.0865, 0.7183, 0.0061, 0.0021)}},
    "k2": {"table": 3, "title": "Spring variation for acceleration and displacement",
           "values": (20500.0, 24000.0, 27500.0),
           "rows": {"Min": (0.9177, 0.6216, 0.0057, 0.0018),
                    "Nominal": (0.9842, 0.6573, 0.0060, 0.0020),
                    "Max": (1.0641, 0.6979, 0.0064, 0.0021)}},
}

#: Why the comparison can only be qualitative; written to study.json and printed.
NOTES = (
    "The paper's random road is not defined (no ISO 8608 class, PSD, band or seed); "
    "this study uses iso8608:C with seed 1, so absolute values are not comparable.",
    "The paper's tables are not self-consistent: Table 1's acceleration and displacement "
    "columns are identical (0.8275/0.5595, 0.7122/0.4893, 0.8990/0.5999), which cannot both "
    "be right in m/s^2 and m.",
    "Table 1's nominal row (0.7122 / 0.4893) differs from the nominal row of Tables 2 and 3 "
    "(0.9842 / 0.6573), although all three nominal cases are the same vehicle on the same road.",
    "The paper does not say which body its 'acceleration' and 'displacement' belong to; "
    "the comparison uses the passenger seat. Nothing here is tuned to match the paper.",
)

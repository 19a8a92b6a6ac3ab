"""CLI tables fit an 80-column terminal and never cut a number."""

from rich.console import Console

from flexarm.cli.common import fit_table, format_value
from flexarm.cli.reproduce import records_tables
from flexarm.reproduce.study import Record, StudyReport


def _render(table) -> list[str]:
    console = Console(width=80, record=True, color_system=None)
    console.print(table)
    return console.export_text().splitlines()


def test_records_tables_fit_80_columns_with_every_number_whole():
    rep = StudyReport("liu2018", "Bounded adaptive output-feedback tracking of flexible-joint arms")
    values = [0.0123456789, 1.5e-07, 123456.789, 3.14159e12]
    for i, v in enumerate(values):
        rep.records.append(Record("liu2018", "strong sweep k=50 [alternative]",
                                  "BA-OFT+CC (bounded adaptive)",
                                  f"adjusting time of the second joint into the band {i}", "s", v * 1.1, v))
    tables = records_tables(rep)
    assert len(tables) == 1  # one table per experiment, its name in the title
    lines = _render(tables[0])
    assert max(map(len, lines)) <= 80
    text = "\n".join(lines)
    assert "…" not in text and "..." not in text
    for v in values:
        assert format_value(v) in text and format_value(1.1 * v) in text  # each number on one line, whole


def test_a_wide_numeric_table_fits_80_columns():
    cols = ["scenario", "controller", "period us", "ctrl us/step", "sim us/step", "ctrl share of T",
            "real-time x", "compiled loop x"]
    table = fit_table("per-step costs", cols, text=("scenario", "controller"))
    numbers = [1000.0, 12.3456, 523.125, 0.0123457, 1.8765, 45.6789]
    table.add_row("deluca1998_flexible/rest_to_rest", "state_trajectory_regulator",
                  *map(format_value, numbers))
    text = "\n".join(lines := _render(table))
    assert max(map(len, lines)) <= 80 and "…" not in text
    for v in numbers:
        assert format_value(v) in text

"""The foundation's demo scenarios, run as a 'study' so that ``reproduce all`` covers them."""

from __future__ import annotations

from flexarm.registry import register_study
from flexarm.reproduce.study import Record, StudyContext, StudyReport
from flexarm.scenario import list_scenarios, load_scenario, run_scenario

DEMO_METRICS = (("rms_e_total", "rad"), ("max_abs_u", "N m"), ("real_time_factor", "-"))


@register_study("demo", title="Foundation demo scenarios (no published numbers)")
def reproduce_demo(ctx: StudyContext) -> StudyReport:
    report = StudyReport("demo", "Foundation demo scenarios")
    names = [n for n in list_scenarios() if n.startswith("demo/")]
    with ctx.task("demo scenarios", len(names)) as task:
        for name in names:
            overrides = {"simulation.duration_s": 0.2} if ctx.quick else None
            sc = load_scenario(name, overrides)
            result = run_scenario(sc)
            for metric, unit in DEMO_METRICS:
                value = result.metrics[metric]
                values = value if isinstance(value, list) else [value]
                for i, v in enumerate(values):
                    label = metric if len(values) == 1 else f"{metric}[{i + 1}]"
                    report.records.append(Record("demo", name, sc.controller.type, label, unit, None, v))
            png = ctx.out_dir / f"{name.replace('/', '_').replace(':', '_')}.png"
            result.plot(png)
            report.figures.append(png)
            task.advance()
    return report

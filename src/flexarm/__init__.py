"""flexarm: model, simulate and control flexible robots.

Layers (imports point down only)::

    cli, report, sweep        user-facing
    reproduce                 one module per published study
    scenario                  TOML experiment files -> validated objects
    sim                       sampled-data closed loop, Result
    control, paths            controllers, references and geometric paths
    models                    plants
"""

from flexarm.cachedir import configure_numba_cache

__version__ = "0.1.0"

configure_numba_cache()

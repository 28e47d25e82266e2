"""crane_sim as an FMI 2.0 co-simulation FMU (docs/fmu.md).

variables: the FMU's parameters, inputs and outputs, read from the schema; stepper: the
communication steps on the core, without pythonfmu; slave and commander: the pythonfmu
classes; build: ``crane-sim fmu``; cosim: ``crane-sim cosim`` on libcosimpy. Only slave,
commander, build and cosim import the FMU extra (requirements-fmu.txt).
"""

DEFAULT_COSIM_CRANE = 'antisway_demo.yaml'
"""The params file in config/ that ``crane-sim cosim`` builds the crane FMU from without
--params (its help, docs/fmu.md and config/cosim/OspSystemStructure.xml say this one)."""

<?xml version="1.0" encoding="UTF-8"?>
<!-- crane_sim's crane FMU driven by its commander FMU (a ZVD-shaped slew, commander.yaml) on
     the Open Simulation Platform. "crane-sim cosim config/cosim/OspSystemStructure.xml
     (output option) DIR" builds both FMUs into DIR, the crane from its params option (default
     config/antisway_demo.yaml), and runs this structure there with libcosimpy (docs/fmu.md). -->
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"
                    version="0.1">
    <StartTime>0.0</StartTime>
    <BaseStepSize>0.02</BaseStepSize>
    <Algorithm>fixedStep</Algorithm>
    <Simulators>
        <Simulator name="commander" source="commander.fmu"/>
        <Simulator name="crane" source="crane.fmu">
            <InitialValues>
                <InitialValue variable="commander">
                    <String value="inputs"/>
                </InitialValue>
                <InitialValue variable="integrator.method">
                    <String value="fixed_step"/>
                </InitialValue>
            </InitialValues>
        </Simulator>
    </Simulators>
    <Connections>
        <VariableConnection>
            <Variable simulator="commander" name="command.slew_rad_per_s"/>
            <Variable simulator="crane" name="command.slew_rad_per_s"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="commander" name="command.luff_cylinder_m_per_s"/>
            <Variable simulator="crane" name="command.luff_cylinder_m_per_s"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="commander" name="command.telescope_m_per_s"/>
            <Variable simulator="crane" name="command.telescope_m_per_s"/>
        </VariableConnection>
        <VariableConnection>
            <Variable simulator="commander" name="command.winch_m_per_s"/>
            <Variable simulator="crane" name="command.winch_m_per_s"/>
        </VariableConnection>
    </Connections>
</OspSystemStructure>

<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PiSpeedControllerC" guid="74bd32a4-f7ed-11f1-a8c6-02fc00000001" generationTool="agv-cosim build_c (gcc)" variableNamingConvention="structured" description="PI wheel-speed controller, eqs (15)-(17), written in C" author="agv-cosim">
	<CoSimulation modelIdentifier="PiSpeedControllerC" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUstate="false" canSerializeFMUstate="false" canNotUseMemoryManagementFunctions="true">
		<SourceFiles>
			<File name="PiSpeedControllerC.c"/>
		</SourceFiles>
	</CoSimulation>
	<LogCategories>
		<Category name="logStatusWarning" description="Log messages with fmi2Warning status."/>
		<Category name="logStatusDiscard" description="Log messages with fmi2Discard status."/>
		<Category name="logStatusError" description="Log messages with fmi2Error status."/>
		<Category name="logStatusFatal" description="Log messages with fmi2Fatal status."/>
		<Category name="logAll" description="Log all messages."/>
	</LogCategories>
	<ModelVariables>
		<ScalarVariable name="Kp" valueReference="0" description="proportional gain K_Vp, (16) [N.m.s/m]" causality="parameter" variability="fixed">
			<Real start="100"/>
		</ScalarVariable>
		<ScalarVariable name="Ki" valueReference="1" description="integral gain K_VI, (16) [N.m/m]" causality="parameter" variability="fixed">
			<Real start="1000"/>
		</ScalarVariable>
		<ScalarVariable name="M_max" valueReference="2" description="torque limit with anti-windup, +inf = none [N.m]" causality="parameter" variability="fixed">
			<Real start="INF"/>
		</ScalarVariable>
		<ScalarVariable name="v_ref" valueReference="3" description="wheel speed reference [m/s]" causality="input" variability="continuous">
			<Real start="0"/>
		</ScalarVariable>
		<ScalarVariable name="v" valueReference="4" description="measured wheel speed (previous plant step, (15)) [m/s]" causality="input" variability="continuous">
			<Real start="0"/>
		</ScalarVariable>
		<ScalarVariable name="M" valueReference="5" description="wheel torque [N.m]" causality="output" variability="continuous" initial="exact">
			<Real start="0"/>
		</ScalarVariable>
	</ModelVariables>
	<ModelStructure>
		<Outputs>
			<Unknown index="6"/>
		</Outputs>
	</ModelStructure>
</fmiModelDescription>

"""Generated FMI 2.0 call sequences against the crane FMU (hypothesis's rule-based state
machine), the FMU in a master of its own process (fmi_worker.py), so that a crash is seen.

Each rule is one FMI call (or a short sequence), allowed or not in the instance's state, with
good or bad values; the model (Model) says what FMI 2.0 and docs/fmu.md give: fmi2OK where the
call is allowed and its values good; fmi2Discard for a refused step (and every step after it);
fmi2Fatal (pythonfmu's status of a raised error) for a call FMI 2.0 does not allow in that state,
a bad value or type, and every call after it until fmi2Reset; and the String output last_error
holding a reason after each refusal. Several instances live side by side; FMU states are got,
set, freed, serialized, damaged and read back; fmi2Reset followed by a good sequence gives a
fresh instance's outputs to the bit; a rolled-back or deserialized state steps on to the
same bits. test_fmu_machine.py runs it small; benchmarks/fuzz_fmu.py large.
"""
from __future__ import annotations

import copy
import json
import math
import select
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hypothesis import strategies as st
from hypothesis.stateful import (
    Bundle,
    RuleBasedStateMachine,
    consumes,
    initialize,
    invariant,
    precondition,
    rule,
)

OK, DISCARD, FATAL = 0, 2, 4
INSTANTIATED, INIT, STEP, FAILED, TERMINATED = (
    'instantiated', 'initialization', 'step complete', 'step failed', 'terminated')
READABLE = (INIT, STEP, FAILED, TERMINATED)
H = 0.02
"""The good communication step, s."""
HANG_S = 120.0
"""A call unanswered this long is a hang (the first instantiation compiles or loads numba's
cache: tens of seconds on a loaded machine)."""
START = {'load.mass_kg': 50.0, 'substeps': 20, 'integrator.method': 'adaptive',
         'commander': 'duty_cycle', 'rope.torsion': False}
"""The fixed parameters the machine sets, at their start values in config/paper_cycle.yaml."""
GOOD = {'load.mass_kg': [50.0, 80.0], 'substeps': [20, 40],
        'integrator.method': ['fixed_step', 'adaptive'], 'commander': ['duty_cycle', 'inputs'],
        'max_rate.slew_rad_per_s': [0.5, 0.3], 'command.slew_rad_per_s': [0.0, 0.1, -0.1],
        'rope.torsion': [False]}
BAD = {'load.mass_kg': [-5.0, math.nan, math.inf], 'substeps': [0, -3],
       'integrator.method': ['euler'], 'commander': ['no_such_commander'],
       'max_rate.slew_rad_per_s': [-1.0, math.nan]}
BAD_INPUTS = [math.nan, 0.9]
"""Rate inputs that are set (fmi2OK) but refuse the step under commander inputs."""
KIND = {'load.mass_kg': 'Real', 'substeps': 'Integer', 'integrator.method': 'String',
        'commander': 'String', 'max_rate.slew_rad_per_s': 'Real',
        'command.slew_rad_per_s': 'Real', 'rope.torsion': 'Boolean'}
OUTPUTS = ['hook_x', 'hook_y', 'hook_z', 'tension', 'slew_rate']
COUNTS: Counter[str] = Counter()
"""Per sequence (example): its outcome (benchmarks/fuzz_fmu.py prints them)."""
PROGRESS = {'every': 0}
"""Print the counts on stderr every this many sequences (0: never; fuzz_fmu.py sets it)."""


class WorkerDied(AssertionError):
    """The master's process died (a crash) or stopped answering (a hang)."""


class Worker:
    """fmi_worker.py in a child process, one JSON line a call."""

    def __init__(self, fmu: Path) -> None:
        self.fmu = fmu
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name(
            'fmi_worker.py')), str(fmu)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True)
        self.reference: list[float] | None = None
        self.calls: list[str] = []

    def request(self, **request: Any) -> tuple[int, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.calls = (self.calls + [json.dumps(request)])[-20:]
        try:
            self.proc.stdin.write(json.dumps(request) + '\n')
            self.proc.stdin.flush()
        except BrokenPipeError:
            pass
        ready, _, _ = select.select([self.proc.stdout], [], [], HANG_S)
        if not ready:
            self.proc.kill()
            COUNTS['hang'] += 1
            raise WorkerDied(f'no answer within {HANG_S} s to {request}')
        line = self.proc.stdout.readline()
        if not line:
            code = self.proc.wait()
            COUNTS['crash'] += 1
            raise WorkerDied(f'the master process died (exit {code}) at {request}; last calls '
                             f'{self.calls}; stderr {self.proc.stderr.read()[-2000:]!r}')
        answer = json.loads(line)
        return int(answer['status']), answer['value']

    def close(self) -> int:
        """Ask the worker to exit; its exit status (a crash at exit is not 0)."""
        if self.proc.poll() is None:
            assert self.proc.stdin is not None
            self.proc.stdin.write(json.dumps({'op': 'exit'}) + '\n')
            self.proc.stdin.close()
        return self.proc.wait(timeout=HANG_S)


WORKER: dict[str, Worker] = {}


def worker(fmu: Path) -> Worker:
    """The live worker of fmu (a new one after a death)."""
    found = WORKER.get('w')
    if found is None or found.proc.poll() is not None or found.fmu != fmu:
        WORKER['w'] = found = Worker(fmu)
    return found


@dataclass
class Model:
    """What one instance should be: its FMI state and what was set."""

    mode: str = INSTANTIATED
    fatal: bool = False
    t: float = 0.0
    values: dict[str, Any] = field(default_factory=lambda: dict(START))
    slew_input: float = 0.0
    said: bool = False
    """Whether last_error should hold a reason."""

    def good_step(self) -> bool:
        """Whether a good step from here steps (else: discard)."""
        bad_input = not (math.isfinite(self.slew_input) and abs(self.slew_input) <= 0.3)
        return self.mode == STEP and not (self.values['commander'] == 'inputs' and bad_input)


@dataclass
class Instance:
    handle: int
    model: Model
    vr: dict[str, int]


@dataclass
class State:
    model: Model | None
    """None: damaged bytes read back (fmi2SetFMUstate refuses it)."""
    handle: int


class FmiMachine(RuleBasedStateMachine):
    """The FMU's instances and states under generated calls (FMU: the class attribute set by
    make_machine)."""

    FMU: Path = Path()
    VR: dict[str, int] = {}
    instances = Bundle('instances')
    states = Bundle('states')
    blobs = Bundle('blobs')

    def __init__(self) -> None:
        super().__init__()
        self.w = worker(self.FMU)
        self.live: list[Instance] = []
        self.errors = 0
        self.silent: list[str] = []

    # -- the calls and what they must answer --------------------------------------------------
    def call(self, inst: Instance, method: str, *args: Any) -> tuple[int, Any]:
        return self.w.request(op='call', id=inst.handle, method=method, args=list(args))

    def expect(self, inst: Instance, got: int, want: int, what: str) -> None:
        if want == OK and got != OK:
            raise AssertionError(f'{what}: status {got}, expected fmi2OK (model {inst.model})')
        if want != OK and got == OK:
            self.silent.append(what)
            raise AssertionError(f'{what}: accepted (fmi2OK), expected status {want} (model '
                                 f'{inst.model})')
        assert got == want, f'{what}: status {got}, expected {want} (model {inst.model})'
        if want == FATAL:
            inst.model.fatal = True
        if want != OK:
            inst.model.said = True
            self.errors += 1

    def guarded(self, inst: Instance, allowed: bool) -> int:
        """The status of a call that reaches the FMU's Python: fatal after a fatal, or where
        FMI 2.0 does not allow it."""
        return OK if allowed and not inst.model.fatal else FATAL

    # -- instances ----------------------------------------------------------------------------
    @initialize(target=instances)
    def first(self) -> Instance:
        return self._instantiate()

    @precondition(lambda self: len(self.live) < 3)
    @rule(target=instances)
    def instantiate(self) -> Instance:
        return self._instantiate()

    def _instantiate(self) -> Instance:
        status, handle = self.w.request(op='instantiate', name=f'i{len(self.live)}')
        assert status == OK, handle
        inst = Instance(handle, Model(), self.VR)
        self.live.append(inst)
        return inst

    @precondition(lambda self: len(self.live) > 1)
    @rule(inst=consumes(instances))
    def free_instance(self, inst: Instance) -> None:
        if inst in self.live:
            status, value = self.w.request(op='free', id=inst.handle)
            assert status == OK, value
            self.live.remove(inst)

    # -- the FMI state machine ----------------------------------------------------------------
    @rule(inst=instances)
    def setup_experiment(self, inst: Instance) -> None:
        if inst not in self.live:
            return
        want = self.guarded(inst, inst.model.mode == INSTANTIATED)
        self.expect(inst, self.call(inst, 'setupExperiment', None, 0.0)[0], want,
                    'setupExperiment')

    @rule(inst=instances)
    def enter_initialization(self, inst: Instance) -> None:
        if inst not in self.live:
            return
        want = self.guarded(inst, inst.model.mode == INSTANTIATED)
        self.expect(inst, self.call(inst, 'enterInitializationMode')[0], want,
                    'enterInitializationMode')
        if want == OK:
            inst.model.mode = INIT

    @rule(inst=instances)
    def exit_initialization(self, inst: Instance) -> None:
        if inst not in self.live:
            return
        want = self.guarded(inst, inst.model.mode == INIT)
        self.expect(inst, self.call(inst, 'exitInitializationMode')[0], want,
                    'exitInitializationMode')
        if want == OK:
            inst.model.mode = STEP

    @rule(inst=instances, kind=st.sampled_from(['good', 'zero', 'negative', 'nan', 'late']))
    def do_step(self, inst: Instance, kind: str) -> None:
        if inst not in self.live:
            return
        m = inst.model
        t, h = {'good': (m.t, H), 'zero': (m.t, 0.0), 'negative': (m.t, -H),
                'nan': (m.t, math.nan), 'late': (m.t + 1.0, H)}[kind]
        if m.fatal or m.mode not in (STEP, FAILED):
            want = FATAL
        elif kind == 'good' and m.good_step():
            want = OK
        else:
            want = DISCARD
        self.expect(inst, self.call(inst, 'doStep', t, h)[0], want, f'doStep {kind}')
        if want == OK:
            m.t += H
        elif want == DISCARD:
            m.mode = FAILED

    @rule(inst=instances)
    def terminate(self, inst: Instance) -> None:
        if inst not in self.live:
            return
        want = self.guarded(inst, inst.model.mode in (STEP, FAILED))
        self.expect(inst, self.call(inst, 'terminate')[0], want, 'terminate')
        if want == OK:
            inst.model.mode = TERMINATED

    @rule(inst=instances)
    def reset(self, inst: Instance) -> None:
        if inst not in self.live:
            return
        self.expect(inst, self.call(inst, 'reset')[0], OK, 'reset')
        inst.model = Model()

    # -- variables ----------------------------------------------------------------------------
    @rule(inst=instances, name=st.sampled_from(sorted(GOOD)), good=st.booleans(),
          pick=st.integers(0, 2))
    def set_variable(self, inst: Instance, name: str, good: bool, pick: int) -> None:
        if inst not in self.live:
            return
        m = inst.model
        choices = GOOD[name] if good or name not in BAD else BAD[name]
        value = choices[pick % len(choices)]
        if name == 'command.slew_rad_per_s' and not good:
            value = BAD_INPUTS[pick % 2]
        allowed = m.mode != TERMINATED and (good or name not in BAD)
        if allowed and name in START and m.mode in (STEP, FAILED):
            allowed = value == m.values[name]
        want = self.guarded(inst, allowed)
        kind = KIND[name]
        args = [[self.VR[name]], [value]]
        if kind == 'Integer':
            args[1] = [int(value)]
        self.expect(inst, self.call(inst, f'set{kind}', *args)[0], want,
                    f'set{kind} {name} = {value!r}')
        if want == OK:
            if name == 'command.slew_rad_per_s':
                m.slew_input = value
            elif name in START:
                m.values[name] = value

    @rule(inst=instances, what=st.sampled_from(['output', 'integer', 'string', 'boolean',
                                                 'wrong_type', 'no_such_vr', 'set_output',
                                                 'set_wrong_type']))
    def get_variable(self, inst: Instance, what: str) -> None:
        if inst not in self.live:
            return
        vr = self.VR
        method, args = {
            'output': ('getReal', [[vr[n] for n in OUTPUTS]]),
            'integer': ('getInteger', [[vr['substeps']]]),
            'string': ('getString', [[vr['commander'], vr['integrator.method']]]),
            'boolean': ('getBoolean', [[vr['rope.torsion']]]),
            'set_wrong_type': ('setBoolean', [[vr['load.mass_kg']], [True]]),
            'wrong_type': ('getInteger', [[vr['load.mass_kg']]]),
            'no_such_vr': ('getReal', [[100000]]),
            'set_output': ('setReal', [[vr['hook_x']], [1.0]]),
        }[what]
        allowed = (inst.model.mode in READABLE and what in ('output', 'integer', 'string',
                                                           'boolean'))
        status, value = self.call(inst, method, *args)
        self.expect(inst, status, self.guarded(inst, allowed), f'{method} {what}')
        if status == OK and what == 'output':
            assert all(math.isfinite(x) for x in value), value
        if status == OK and what == 'boolean':
            assert value == [inst.model.values['rope.torsion']], value
        if status == OK and what == 'string':
            assert value == [inst.model.values['commander'],
                             inst.model.values['integrator.method']], value

    @invariant()
    def last_error_says_why(self) -> None:
        """last_error answers in every state; it holds a reason after every refusal."""
        for inst in self.live:
            status, value = self.call(inst, 'getString', [self.VR['last_error']])
            assert status == OK, value
            assert bool(value[0]) == inst.model.said, (value, inst.model)

    # -- FMU states ---------------------------------------------------------------------------
    @rule(target=states, inst=instances)
    def get_state(self, inst: Instance) -> State:
        if inst not in self.live:
            return State(None, -1)
        status, handle = self.call(inst, 'getFMUstate')
        self.expect(inst, status, self.guarded(inst, True), 'getFMUstate')
        return State(copy.deepcopy(inst.model) if status == OK else None,
                     handle if status == OK else -1)

    @rule(inst=instances, state=states)
    def set_state(self, inst: Instance, state: State) -> None:
        if inst not in self.live or state.handle < 0:
            return
        want = self.guarded(inst, state.model is not None)
        self.expect(inst, self.call(inst, 'setFMUstate', state.handle)[0], want,
                    'setFMUstate' + (' (damaged bytes)' if state.model is None else ''))
        if want == OK:
            assert state.model is not None
            inst.model = copy.deepcopy(state.model)

    @rule(inst=instances, state=consumes(states))
    def free_state(self, inst: Instance, state: State) -> None:
        if inst not in self.live or state.handle < 0:
            return
        self.expect(inst, self.call(inst, 'freeFMUstate', state.handle)[0], OK,
                    'freeFMUstate')
        state.handle = -1

    @rule(target=blobs, inst=instances, state=states)
    def serialize(self, inst: Instance, state: State) -> State:
        if inst not in self.live or state.handle < 0:
            return State(None, -1)
        status, value = self.call(inst, 'serializeFMUstate', state.handle)
        # pythonfmu calls the class for it: it answers even on an instance that failed.
        self.expect(inst, status, OK, 'serializeFMUstate')
        return State(copy.deepcopy(state.model), value[0])

    @rule(target=states, inst=instances, blob=blobs, damage=st.one_of(
        st.none(), st.integers(0, 10 ** 6)))
    def deserialize(self, inst: Instance, blob: State, damage: int | None) -> State:
        if inst not in self.live or blob.handle < 0:
            return State(None, -1)
        args = [blob.handle] + ([damage + 1] if damage is not None else [])
        status, handle = self.call(inst, 'deSerializeFMUstate', *args)
        self.expect(inst, status, OK, 'deSerializeFMUstate')
        return State(None if damage is not None else copy.deepcopy(blob.model), handle)

    # -- bit for bit --------------------------------------------------------------------------
    def _good_start(self, inst: Instance) -> list[float]:
        """setupExperiment, initialization with fixed_step, 5 good steps: the outputs."""
        for method, args in (('setupExperiment', [None, 0.0]), ('enterInitializationMode', []),
                             ('setString', [[self.VR['integrator.method']], ['fixed_step']]),
                             ('exitInitializationMode', [])):
            status, value = self.call(inst, method, *args)
            assert status == OK, (method, value)
        for k in range(5):
            status, value = self.call(inst, 'doStep', k * H, H)
            assert status == OK, value
        status, value = self.call(inst, 'getReal', [self.VR[n] for n in OUTPUTS])
        assert status == OK, value
        inst.model = Model(mode=STEP, t=5 * H, values=START | {'integrator.method': 'fixed_step'})
        return list(value)

    @rule(inst=instances)
    def reset_is_a_fresh_instance(self, inst: Instance) -> None:
        """fmi2Reset, then a good sequence: a fresh instance's outputs, to the bit."""
        if inst not in self.live:
            return
        if self.w.reference is None:
            fresh = self._instantiate()
            self.w.reference = self._good_start(fresh)
            self.w.request(op='free', id=fresh.handle)
            self.live.remove(fresh)
        self.expect(inst, self.call(inst, 'reset')[0], OK, 'reset')
        inst.model = Model()
        assert _bits(self._good_start(inst)) == _bits(self.w.reference)

    @rule(inst=instances, other=instances, serialized=st.booleans())
    def state_steps_on_the_same(self, inst: Instance, other: Instance, serialized: bool) -> None:
        """A state got from inst (serialized and read back, or not) and set into other steps
        on to inst's own outputs, to the bit."""
        if inst not in self.live or other not in self.live or other is inst:
            return
        if not inst.model.good_step() or inst.model.fatal or other.model.fatal:
            return
        status, handle = self.call(inst, 'getFMUstate')
        assert status == OK, handle
        if serialized:
            status, (blob, _) = self.call(inst, 'serializeFMUstate', handle)
            assert status == OK
            self.call(inst, 'freeFMUstate', handle)
            status, handle = self.call(other, 'deSerializeFMUstate', blob)
            assert status == OK, handle
        status, value = self.call(other, 'setFMUstate', handle)
        assert status == OK, value
        other.model = copy.deepcopy(inst.model)
        runs = []
        for one in (inst, other):
            for k in range(3):
                status, value = self.call(one, 'doStep', one.model.t + k * H, H)
                assert status == OK, value
            runs.append(self.call(one, 'getReal', [self.VR[n] for n in OUTPUTS])[1])
            one.model.t += 3 * H
        self.call(other, 'freeFMUstate', handle)
        assert _bits(runs[0]) == _bits(runs[1]), runs

    def teardown(self) -> None:
        outcome = 'documented result' if not self.errors else 'clear error'
        if self.silent:
            outcome = 'silent'
        if self.w.proc.poll() is None:
            status, value = self.w.request(op='clear')
            assert status == OK, value
        COUNTS[outcome] += 1
        if PROGRESS['every'] and sum(COUNTS.values()) % PROGRESS['every'] == 0:
            print(f'  {sum(COUNTS.values())} sequences: {dict(COUNTS)}', file=sys.stderr,
                  flush=True)


def _bits(values: list[float]) -> list[str]:
    return [float(v).hex() for v in values]


def make_machine(fmu: Path) -> type[FmiMachine]:
    """The machine of a built FMU (its value references read from its modelDescription)."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))

    class Machine(FmiMachine):
        FMU = fmu
        VR = {v.name: v.valueReference for v in md.modelVariables}
    return Machine

"""A co-simulation master in a process of its own: fmpy's FMU2Slave driven by JSON lines.

    python fmi_worker.py CRANE.fmu

Reads one request a line on stdin and answers one line on stdout, so that the process that
sends the calls (fmi_machine.py) sees a crash of the FMU as this process's death, not its own.
Requests: {"op": "instantiate", "name": N} -> the instance's id; {"op": "call", "id": I,
"method": M, "args": [...]} -> FMU2Slave.M(*args) (FMU states and serialized bytes stay here,
named by handles: getFMUstate and deSerializeFMUstate answer a handle, serializeFMUstate a
handle of the bytes and their length); {"op": "free", "id": I}; {"op": "clear"} (every
state and instance freed); {"op": "exit"}. An answer is
{"status": S, "value": V}: S is 0 for a call that returned, the FMI status fmpy raised, or -1
with the exception's text for anything else.
"""
from __future__ import annotations

import json
import sys
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


class Master:
    """The instances, FMU states and serialized states of one FMU, by handle."""

    def __init__(self, path: str) -> None:
        self.md = read_model_description(path)
        self.folder = extract(path)
        self.instances: dict[int, FMU2Slave] = {}
        self.states: dict[int, Any] = {}
        self.blobs: dict[int, bytes] = {}
        self.next = 1

    def _handle(self) -> int:
        self.next += 1
        return self.next

    def instantiate(self, name: str) -> int:
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.folder,
                        modelIdentifier=self.md.coSimulation.modelIdentifier,
                        instanceName=name)
        fmu.instantiate(loggingOn=False)
        handle = self._handle()
        self.instances[handle] = fmu
        return handle

    def call(self, handle: int, method: str, args: list[Any]) -> Any:
        fmu = self.instances[handle]
        if method == 'getFMUstate':
            state = fmu.getFMUstate()
            key = self._handle()
            self.states[key] = state
            return key
        if method in ('setFMUstate', 'freeFMUstate'):
            state = self.states[args[0]]
            if method == 'freeFMUstate':
                del self.states[args[0]]
            return getattr(fmu, method)(state)
        if method == 'serializeFMUstate':
            raw = fmu.serializeFMUstate(self.states[args[0]])
            key = self._handle()
            self.blobs[key] = raw
            return [key, len(raw)]
        if method == 'deSerializeFMUstate':
            raw = self.blobs[args[0]]
            if len(args) > 1 and args[1]:
                flip = args[1] % len(raw)
                raw = raw[:flip] + bytes([raw[flip] ^ 0x40]) + raw[flip + 1:]
            key = self._handle()
            self.states[key] = fmu.deSerializeFMUstate(raw)
            return key
        if method == 'getString':
            return [s.decode() if isinstance(s, bytes) else s for s in fmu.getString(args[0])]
        return getattr(fmu, method)(*args)

    def free(self, handle: int) -> None:
        self.instances.pop(handle).freeInstance()

    def clear(self) -> None:
        """Free every FMU state (through any instance: pythonfmu releases the object) and
        every instance; forget the serialized bytes."""
        if self.instances:
            fmu = next(iter(self.instances.values()))
            for state in self.states.values():
                fmu.freeFMUstate(state)
        self.states.clear()
        self.blobs.clear()
        for handle in list(self.instances):
            self.free(handle)


def main(path: str) -> int:
    master = Master(path)
    for line in sys.stdin:
        request = json.loads(line)
        op = request['op']
        if op == 'exit':
            break
        try:
            if op == 'instantiate':
                value = master.instantiate(request['name'])
            elif op == 'free':
                value = master.free(request['id'])
            elif op == 'clear':
                value = master.clear()
            else:
                value = master.call(request['id'], request['method'], request['args'])
            answer = {'status': 0, 'value': value}
        except FMICallException as err:
            answer = {'status': int(err.status), 'value': str(err)}
        except Exception as err:  # noqa: BLE001 (reported to the machine, which fails)
            answer = {'status': -1, 'value': f'{type(err).__name__}: {err}'}
        sys.stdout.write(json.dumps(answer) + '\n')
        sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))

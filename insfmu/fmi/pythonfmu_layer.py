"""What pythonfmu 0.7's C++ layer does with a failing call, and how a slave survives it.

Read in its source (NTNU-IHB/PythonFMU, ``src/pythonfmu/PySlaveInstance.cpp`` and
``fmi2.cpp``; the wheel ships only the built ``libpythonfmu-export.so``):

1. **Statuses.** Every entry point calls the slave's Python method; a Python exception
   goes to ``handle_py_exception``, which throws ``fatal_error``, and ``fmi2.cpp`` returns
   **fmi2Fatal** for it. ``do_step`` returning False gives fmi2Discard with the
   "terminated" flag (fmpy's ``simulate_fmu`` takes that for a normal end). Nothing a
   Python slave does yields fmi2Error: fmi2Fatal is the only failure status it can give.
2. **The exception path frees the instance.** ``handle_py_exception`` first calls
   ``cleanPyObject``, which releases the instance's references to the slave object, its
   class and its log queue, without clearing them; the destructor (fmi2FreeInstance)
   releases them a second time. So after one exception the slave object is freed while
   the C++ side still calls it (fmi2Terminate, fmi2FreeInstance, getters): a use after
   free that corrupts the interpreter a few calls later. :func:`keep_alive` takes two
   references to each of the three before the exception is raised (one was measured to
   be too few: 100 instances failing in fmi2ExitInitializationMode and freed crashed the
   interpreter after 41 with one, after 13 with none, never with two; the objects leak, a
   few kB per failed instance).
3. **Messages are dropped unless loggingOn.** The C++ logger forwards a message, of any
   status, only when the host instantiated with ``loggingOn`` (fmpy's ``simulate_fmu``
   does not by default), although FMI 2.0 (§2.1.5) makes only *debug* logging optional.
   :class:`HostLogger` calls the host's ``fmi2CallbackLogger`` itself for errors when
   debug logging is off, from the C++ logger object whose address pythonfmu passes to the
   slave (``logger``); it checks the object's layout (the instance name it holds) first
   and falls back to pythonfmu's queue if the layout is not the one of 0.7.0.

Public: :class:`HostLogger`, :func:`keep_alive`.
"""
from __future__ import annotations

import ctypes

#: offsets in pythonfmu 0.7.0's ``Fmi2Logger`` (x86-64 Itanium ABI, read in the disassembly of
#: ``Fmi2Logger::debugLog``): the debug-logging flag, the instance name (a std::string: data
#: pointer, length), the ``fmi2CallbackFunctions*``; in that struct, ``logger`` and
#: ``componentEnvironment``
_DEBUG, _NAME, _NAME_LENGTH, _FUNCTIONS = 8, 16, 24, 72
_CALLBACK, _ENVIRONMENT = 0, 32
_CALLBACK_TYPE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                  ctypes.c_char_p)
#: references taken by :func:`keep_alive`, never released
_KEPT: list = []


def keep_alive(slave) -> None:
    """Balance the references pythonfmu releases on the exception path (module docstring, 2):
    call it just before an exception leaves a slave's FMI entry point."""
    _KEPT.extend(2 * (slave, type(slave), slave.log_queue))


class HostLogger:
    """The host's FMI logger of one instance, when it can be reached (module docstring, 3)."""

    def __init__(self, address: int | None, instance_name: str):
        self._address = address if address and _layout_holds(address, instance_name) else None
        self._name = instance_name.encode("utf-8")

    @property
    def reachable(self) -> bool:
        return self._address is not None

    def debug_logging(self) -> bool:
        """Whether pythonfmu forwards messages (the host set loggingOn)."""
        return self._address is None or ctypes.c_bool.from_address(self._address + _DEBUG).value

    def log(self, status: int, category: str, message: str) -> None:
        """Call the host's ``fmi2CallbackLogger`` with the message (its '%' doubled: FMI
        messages are printf formats)."""
        functions = ctypes.c_void_p.from_address(self._address + _FUNCTIONS).value
        callback = ctypes.c_void_p.from_address(functions + _CALLBACK).value
        environment = ctypes.c_void_p.from_address(functions + _ENVIRONMENT).value
        _CALLBACK_TYPE(callback)(environment, self._name, status, category.encode("utf-8"),
                                 message.replace("%", "%%").encode("utf-8"))


def _layout_holds(address: int, instance_name: str) -> bool:
    """The object at ``address`` holds ``instance_name`` where 0.7.0's Fmi2Logger does, and
    a non-null callbacks pointer."""
    try:
        length = ctypes.c_size_t.from_address(address + _NAME_LENGTH).value
        expected = instance_name.encode("utf-8")
        if length != len(expected):
            return False
        data = ctypes.c_void_p.from_address(address + _NAME).value
        if length < 16 and data != address + _NAME + 16:   # a short name sits in the string itself
            return False
        functions = ctypes.c_void_p.from_address(address + _FUNCTIONS).value
        return bool(data) and bool(functions) and ctypes.string_at(data, length) == expected \
            and bool(ctypes.c_void_p.from_address(functions + _CALLBACK).value)
    except (ValueError, OSError):
        return False

"""Stand-in for MicroPython's `micropython` module on the host: const, schedule, no-op decorators."""

_opt = [0]


def const(x):
    return x


def schedule(func, arg):
    # the board runs func later from the main loop; here it runs at once
    func(arg)
    return True


def alloc_emergency_exception_buf(n):
    pass


def mem_info(*args):
    pass


def qstr_info(*args):
    pass


def stack_use():
    return 0


def heap_lock():
    return 0


def heap_unlock():
    return 0


def kbd_intr(ch):
    pass


def opt_level(*level):
    if level:
        _opt[0] = level[0]
        return None
    return _opt[0]


def native(f):
    return f


viper = native

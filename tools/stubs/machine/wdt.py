"""The IWDG watchdog, reset causes and the soft reset, as on stm32.

A started WDT cannot be stopped: a soft reset (mpremote entering the raw REPL without `resume`)
deletes the Python timers that fed it, and the board resets a timeout later. The IWDG's clock
(LSI) is not accurate: the real timeout is the nominal one times FACTOR (0.68-1.88 on the
STM32F4: 5 s is 3.4-9.4 s); tests set FACTOR to an extreme. In board mode the expiry raises
WatchdogReset from wherever the firmware is (a sleep, a UART write, a flash erase)."""
from .clock import CLOCK
from .events import EVENTS

PWRON_RESET = 1
HARD_RESET = 2
WDT_RESET = 3
DEEPSLEEP_RESET = 4
SOFT_RESET = 5
FACTOR_MIN = 0.68
FACTOR_MAX = 1.88
CAUSE = [PWRON_RESET]  # what reset_cause() says at the next boot


class WatchdogReset(BaseException):
    """The board reset by its watchdog (nothing in the firmware can catch it)."""


class WDT:
    FACTOR = 1.0
    instances = {}

    def __init__(self, id=0, timeout=5000):
        self.id = id
        self.timeout = timeout
        self.feeds = 0
        self.deadline_us = CLOCK.now_us + self.real_us()
        WDT.instances[id] = self  # re-creating reprograms the reload value: it stays started

    def real_us(self):
        return int(self.timeout * 1000 * WDT.FACTOR)

    def feed(self):
        self.feeds += 1
        self.deadline_us = CLOCK.now_us + self.real_us()


def _busy(now_us):
    for w in list(WDT.instances.values()):
        if now_us >= w.deadline_us:
            WDT.instances.clear()
            CAUSE[0] = WDT_RESET
            EVENTS.append(("wdt_reset", now_us))
            raise WatchdogReset("watchdog reset at %.3f s" % (now_us / 1e6))


def reset_cause():
    return CAUSE[0]


def hard_reset(cause=SOFT_RESET):
    """machine.reset() (NVIC reset: reset_cause() says SOFT_RESET) or a power cycle: the IWDG stops."""
    WDT.instances.clear()
    CAUSE[0] = cause


CLOCK.busy.append(_busy)

"""The stub board's event log, shared by its parts (tests read it as machine.EVENTS)."""

# ("pin", id, value) for every write to an output pin (even one that keeps the level),
# ("pin_read", id) for every read of an input pin, ("uart_write", id, bytes) for every UART
# write, ("uart_collision", id) when a write meets bytes still arriving (board mode),
# ("machine_reset",) for reset() and soft_reset(), ("soft_reset",) for a soft reset,
# ("wdt_reset", t_us) when the watchdog expires, ("flash_erase", us) for each erase,
# ("i2c_write", id, addr, reg, bytes) and ("i2c_read", id, addr, reg, nbytes) for I2C transfers.
EVENTS = []

"""Pin map of the STM32F4 Discovery build: UARTs, MAX485 direction pin, IMU I2C, LEDs, buzzer, button."""
NAME = "STM32F4DISC"

SERVO_UART = 6          # USART6: TX PC6 -> MAX485 DI, RX PC7 <- MAX485 RO
SERVO_BAUD = 57600      # RX-28 factory setting (register 4 = 34 -> 57142 bps)
SERVO_DIR_PIN = "PC8"   # MAX485 DE and /RE tied together: high = transmit
SERVO_FLUSH = False     # stm32: UART.write() returns after the last bit left the wire

BT_UART = 2             # USART2: TX PA2 -> module RXD, RX PA3 <- module TXD
BT_BAUD = 115200        # HC-05 set up with AT+UART=115200,0,0 (README); 9600 for an HC-06 as sold

LED_RUN = "PD12"        # green: firmware running (blinks once a second)
LED_WALK = "PD13"       # orange: walking or posing
LED_FAULT = "PD14"      # red: holding after a fault
LED_LINK = "PD15"       # blue: a byte arrived from the phone in the last second
BUZZER = "PE4"          # active buzzer, high = on (as in the thesis)
BUTTON = "PA0"          # blue user button, high when pressed: stop; held at reset: safe mode

IMU_I2C = 1             # I2C1: SCL PB6, SDA PB9 (shared with the CS43L22 audio DAC at 0x4A);
                        # 2 = I2C2 on PB10/PB11; None: no IMU fitted
IMU_ADDR = 0x68         # MPU-6050 with AD0 low (0x69 with AD0 high)
IMU_FREQ = 400000

TICK_HZ = 25
MAX_TEMPERATURE = 70    # C: a servo hotter than this stops the robot
WDT_MS = 5000           # 0 disables the watchdog

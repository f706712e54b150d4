# Builds the LaserSnap firmware for an Arduino Uno (ATmega328P, 16 MHz) with avr-g++ and
# avr-libc from Debian (apt-get install gcc-avr avr-libc avrdude); no Arduino IDE needed.
#   make              -> build/raster_controller.hex build/turntable_controller.hex
#   make flash-raster PORT=/dev/ttyACM0      (avrdude, Uno bootloader at 115200)
#   make flash-turntable PORT=/dev/ttyACM0
# BUILD=dir puts the objects elsewhere (the ctest builds into the CMake build folder).

MCU ?= atmega328p
F_CPU ?= 16000000UL
PORT ?= /dev/ttyACM0
BUILD ?= build
CXX := avr-g++
OBJCOPY := avr-objcopy
SIZE := avr-size
CXXFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu++17 -Wall -Wextra -Werror \
            -fno-exceptions -fno-rtti -fno-threadsafe-statics -ffunction-sections -fdata-sections
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections

COMMON := common/line_protocol.cc common/avr_uart.cc
RASTER_SRCS := raster_controller/raster_controller.cc raster_controller/raster_state_machine.cc $(COMMON)
TURNTABLE_SRCS := turntable_controller/turntable_controller.cc \
                  turntable_controller/turntable_state_machine.cc $(COMMON)

all: $(BUILD)/raster_controller.hex $(BUILD)/turntable_controller.hex

$(BUILD)/raster_controller.elf: $(RASTER_SRCS) $(wildcard */*.h)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) $(LDFLAGS) -o $@ $(RASTER_SRCS)
	$(SIZE) $@

$(BUILD)/turntable_controller.elf: $(TURNTABLE_SRCS) $(wildcard */*.h)
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) $(LDFLAGS) -o $@ $(TURNTABLE_SRCS)
	$(SIZE) $@

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

flash-raster: $(BUILD)/raster_controller.hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

flash-turntable: $(BUILD)/turntable_controller.hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf $(BUILD)

.PHONY: all clean flash-raster flash-turntable

"""Field adapters: the servo switch card (`ssc`), navigation input (`nmea`, `nav`) and the hardware
file that configures both (`config`). Only this package may touch serial ports and sockets inside
`vessel`; frame and sentence encoding and decoding are pure functions over bytes."""

"""CRC-32C (Castagnoli), bit by bit: the tests' own reference, independent of formats/io/crc32c.cpp."""


def crc32c(data):
    crc = 0xFFFFFFFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ (0x82F63B78 if crc & 1 else 0)
    return crc ^ 0xFFFFFFFF

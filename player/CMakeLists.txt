# player (being written)

# The symmetry groups a person lists on 25 furniture models, written by looking at
# their renders (scripts/furniture_gallery.py --legend: each part numbered, with its
# share of the surface, centre and size) and not at any d_ICP. A group is parts that
# are the same piece placed again (moved, turned or mirrored): legs, rails, slats,
# doors, shelves, candle arms. Parts of one kind but another size (a 44 cm and a
# 43 cm rail, a thicker bottom shelf) are not written as copies. Part numbers are
# the builder's (part_003 is 3), for the builder version below.
builder_version: 1
models:
  # Chair
  bs0_armchair: {groups: [[1, 2], [3, 4], [7, 8, 9, 10]]}  # frames, armrest pads, feet
  bs0_deckchair: {groups: [[1, 2], [3, 4], [5, 6, 7], [10, 11], [13, 14]]}
  bsby_kitchenchair: {groups: [[2, 3], [5, 6]]}  # back legs, front legs; the two slats differ
  scopia_beach_chair: {groups: [[4, 5], [6, 7], [12, 13]]}  # wheels, side frames, back racks
  scopia_silla_teca:
    groups:
      - [0, 1]
      - [2, 3]
      - [4, 5]
      - [6, 7]
      - [9, 10]
      - [11, 12]
      - [13, 14, 15, 16, 17, 18]  # back slats
      - [19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32]  # seat slats
  scopia_kitchen_stool: {groups: [[3, 4, 5, 6]]}
  # Table
  bs0_oaktable: {groups: [[2, 3], [4, 5], [7, 8, 9, 10]]}
  bs0_table: {groups: [[0, 1], [3, 4], [6, 7]]}
  scopia_living_room_table: {groups: [[1, 2, 3, 4], [5, 6], [7, 8], [9, 10], [11, 12, 13, 14]]}
  scopia_table_wood_and_iron: {groups: [[2, 3], [4, 5], [6, 7, 8, 9]]}
  scopia_children_table: {groups: [[1, 2], [3, 4], [5, 6, 7, 8]]}
  # StorageFurniture
  bs0_bookcase: {groups: [[1, 2], [3, 5, 7], [8, 9], [10, 11, 12, 13], [14, 15, 16, 17]]}
  bs0_highcabinet: {groups: [[2, 3], [7, 8]]}
  bs0_shelves: {groups: [[1, 2], [3, 4], [5, 6], [8, 9]]}
  bsby_kitchenglassdoorcabinet: {groups: [[3, 4, 5], [7, 8]]}
  scopia_office_furniture1:
    groups: [[1, 2], [4, 5], [6, 7], [8, 9, 10, 11], [17, 18, 20], [21, 22], [23, 25]]
  # Bed
  scopia_captains_bed:
    groups: [[1, 2, 3, 4], [5, 6], [7, 8], [9, 10], [11, 12], [13, 14, 15, 16], [17, 18]]
  scopia_crib:
    groups:
      [[3, 4], [7, 8], [9, 10], [11, 12], [13, 14], [15, 16, 17, 18, 19], [20, 21, 22, 23], [24, 25]]
  scopia_iron_bed: {groups: [[7, 8], [9, 10]]}
  bs0_bed1: {groups: []}
  # Lamp
  bs0_lamp2: {groups: [[2, 3, 4, 5, 6], [7, 8, 9, 10, 11], [12, 13, 14, 15, 16], [19, 20, 21, 22, 23]]}
  bs0_walllight: {groups: [[3, 4, 5, 6, 7, 8, 9, 10, 11, 12]]}  # ten glass drops
  scopia_ceiling_lamp: {groups: []}
  scopia_living_lamp: {groups: []}
  scopia_little_lamp3: {groups: []}

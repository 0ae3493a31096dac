"""Class-name lists of common detector vocabularies (names only; no statistics).

The RSN object data must cover every indoor class of these (test_data.py). Names are as
the vocabularies spell them (underscores, CamelCase); `NOT_OBJECTS` are their catch-all or
non-object classes ("void", "otherprop", "person", ...), which no room prior is written for.
LVIS (1,203 classes) and Objects365 (365) are covered through their indoor classes as
listed here (the subset chosen by the data writer: classes found inside buildings).
"""

from __future__ import annotations

COCO_80 = """person bicycle car motorcycle airplane bus train truck boat traffic_light fire_hydrant
stop_sign parking_meter bench bird cat dog horse sheep cow elephant bear zebra giraffe backpack
umbrella handbag tie suitcase frisbee skis snowboard sports_ball kite baseball_bat
baseball_glove skateboard surfboard tennis_racket bottle wine_glass cup fork knife spoon bowl
banana apple sandwich orange broccoli carrot hot_dog pizza donut cake chair couch
potted_plant bed dining_table toilet tv laptop mouse remote keyboard cell_phone microwave oven
toaster sink refrigerator book clock vase scissors teddy_bear hair_drier toothbrush""".split()

MPCAT40 = """void wall floor chair door table picture cabinet cushion window sofa bed curtain
chest_of_drawers plant sink stairs ceiling toilet stool towel mirror tv_monitor shower column
bathtub counter fireplace lighting beam railing shelving blinds gym_equipment seating
board_panel furniture appliances clothes objects misc unlabeled""".split()

NYU_40 = """wall floor cabinet bed chair sofa table door window bookshelf picture counter blinds
desk shelves curtain dresser pillow mirror floor_mat clothes ceiling books refrigerator
television paper towel shower_curtain box whiteboard person night_stand toilet sink lamp
bathtub bag otherstructure otherfurniture otherprop""".split()

AI2THOR = """AlarmClock AluminumFoil Apple ArmChair BaseballBat BasketBall Bathtub BathtubBasin Bed
Blinds Book Boots Bottle Bowl Box Bread ButterKnife Cabinet Candle CD CellPhone Chair Cloth
CoffeeMachine CoffeeTable CounterTop CreditCard Cup Curtains Desk DeskLamp Desktop DiningTable
DishSponge DogBed Drawer Dresser Dumbbell Egg Faucet Floor FloorLamp Footstool Fork Fridge
GarbageBag GarbageCan HandTowel HandTowelHolder HousePlant Kettle KeyChain Knife Ladle Laptop
LaundryHamper Lettuce LightSwitch Microwave Mirror Mug Newspaper Ottoman Painting Pan
PaperTowelRoll Pen Pencil PepperShaker Pillow Plate Plunger Poster Pot Potato RemoteControl
RoomDecor Safe SaltShaker ScrubBrush Shelf ShelvingUnit ShowerCurtain ShowerDoor ShowerGlass
ShowerHead SideTable Sink SinkBasin SoapBar SoapBottle Sofa Spatula Spoon SprayBottle Statue
Stool StoveBurner StoveKnob TableTopDecor TeddyBear Television TennisRacket TissueBox Toaster
Toilet ToiletPaper ToiletPaperHanger Tomato Towel TowelHolder TVStand VacuumCleaner Vase Watch
WateringCan Window WineBottle""".split()

SCANNET_200 = [
    *"""wall chair floor table door couch cabinet shelf desk office_chair bed pillow sink picture
window toilet bookshelf monitor curtain book armchair coffee_table box refrigerator lamp
kitchen_cabinet towel clothes tv nightstand counter dresser stool cushion plant ceiling bathtub
end_table dining_table keyboard bag backpack toilet_paper printer tv_stand whiteboard blanket
shower_curtain trash_can closet stairs microwave stove shoe computer_tower bottle bin ottoman
bench board washing_machine mirror copier basket sofa_chair file_cabinet fan laptop shower
paper person paper_towel_dispenser oven blinds rack plate blackboard piano suitcase rail
radiator recycling_bin container wardrobe soap_dispenser telephone bucket clock stand light
laundry_basket pipe clothes_dryer guitar toilet_paper_holder seat speaker column bicycle
ladder bathroom_stall shower_wall cup jacket storage_bin coffee_maker dishwasher
paper_towel_roll machine mat windowsill bar toaster bulletin_board ironing_board fireplace
soap_dish kitchen_counter doorframe toilet_paper_dispenser mini_fridge fire_extinguisher ball
hat shower_curtain_rod water_cooler paper_cutter tray shower_door pillar ledge toaster_oven
mouse toilet_seat_cover_dispenser furniture cart storage_container scale tissue_box
light_switch crate power_outlet decoration sign projector closet_door vacuum_cleaner candle
plunger stuffed_animal headphones dish_rack broom guitar_case range_hood dustpan hair_dryer
water_bottle handicap_bar purse vent shower_floor water_pitcher mailbox bowl paper_bag
alarm_clock music_stand projector_screen divider laundry_detergent bathroom_counter object
bathroom_vanity closet_wall laundry_hamper bathroom_stall_door ceiling_light trash_bin
dumbbell stair_rail tube bathroom_cabinet cd_case closet_rod coffee_kettle structure
shower_head keyboard_piano case_of_water_bottles coat_rack storage_organizer folded_chair
fire_alarm power_strip calendar poster potted_plant luggage mattress""".split()
]

OBJECTS365_INDOOR = """chair lamp bottle desk cup cabinet handbag picture_frame helmet book
gloves storage_box leather_shoes flower bench potted_plant bowl pillow boots vase microphone
necklace ring belt monitor backpack umbrella traffic_light speaker watch tie trash_bin
slippers stool barrel bicycle couch sandals basket drum pen pencil carpet cell_phone
camera canned towel candle faucet bed mirror power_outlet sink apple knife fork spoon clock
pot dining_table napkin other_shoes banana cake toilet cabinet_shelf refrigerator laptop
keyboard mouse remote oven toaster microwave cutting_board scissors hair_dryer toothbrush
kettle vacuum_cleaner stuffed_toy teddy_bear fan trolley hanger blackboard tissue
washing_machine bathtub broom baseball_bat tennis_racket skateboard surfboard ladder
stroller extension_cord tape_measure ruler marker paint_brush cleaning_products
extinguisher fire_extinguisher projector printer pliers hammer screwdriver drill
electric_drill shovel guitar piano violin trumpet saxophone cello flute golf_club
dumbbell treadmill game_board chess toiletries cosmetics lipstick comb shampoo
soap facial_cleanser mop cosmetics_mirror bread egg tomato potato onion carrot
broccoli lettuce cucumber pepper green_onion garlic lemon orange strawberry grapes
watermelon pineapple pizza hamburger hot_dog donut sandwich wine_glass coffee_machine
blender rice_cooker tablet paper_towel paddle globe router modem calculator tripod
briefcase wallet suitcase luggage key notepad folder tea_pot jug sushi dates nuts""".split()

LVIS_INDOOR = """alarm_clock apron armchair ashtray backpack ball balloon bandage banner barrel
basket bath_mat bath_towel bathrobe bathtub battery bead bean_bag bed bedspread beer_bottle
beer_can bell bench bicycle binder binoculars birdcage blanket blender blinder book bookcase
bookmark boot bottle bottle_opener bouquet bow_tie bowl box bracelet briefcase broom bucket
bulletin_board business_card cabinet cake calculator calendar camera can can_opener candle
candle_holder canister cap card cardigan carton cash_register cat cellular_telephone chair
chandelier chopping_board chopstick clipboard clock clothes_hamper clothes_line clothespin
coat coat_hanger coatrack coffee_maker coffee_table colander comb computer_keyboard
condiment cone cooking_utensil cork corkboard cornice cotton_swab couch crate crayon crib
cube cup cupboard cupcake curtain cushion cutting_tool deck_chair desk detergent dish
dish_antenna dishrag dishwasher dishwasher_detergent dispenser dog dog_collar doll
doorknob doormat dresser drawer drill drinking_fountain dumbbell dustpan earring easel
electric_chair envelope eraser extension_cord eyeglasses fan faucet file_cabinet
fire_alarm fire_extinguisher fireplace fish_bowl flag flashlight flower_arrangement flowerpot
folding_chair food_processor footstool fork frying_pan futon garbage garbage_truck
glass glove globe grater hairbrush hair_dryer hammer handbag handle hanger headband headset
heater highchair hinge hook hose hot_plate houseplant iron ironing_board jacket jar jean
jewelry jug kettle key kitchen_sink kitchen_table knife knob label ladder ladle lamp
lampshade lanyard laptop_computer laundry_basket lightbulb lip_balm lipstick locker
loveseat magazine magnet mail_slot mailbox marker mask mat measuring_cup medicine
microwave_oven milk mirror mitten mixer monitor mop mouse mousepad mug music_stool
napkin necklace necktie newspaper nightshirt notebook notepad oven paint_can paintbrush
painting pajamas pan paper_plate paper_towel pen pencil pencil_box pencil_sharpener
pepper_mill perfume person phonograph_record photograph piano picture_frame pillow
pitcher place_mat plastic_bag plate pliers plow polo_shirt pop pot potholder pouch
printer projector pullover quilt radiator radio recliner refrigerator remote_control
rocking_chair rubber_band rug ruler saltshaker sandal saucepan saucer scale scarf
scissors screwdriver scrubbing_brush shampoo shaver shawl shelf shirt shoe shopping_bag
shopping_cart shovel shower_cap shower_curtain shower_head sink slipper soap
soap_dispenser sock sofa_bed sponge spoon spotlight spray_bottle stapler statue
step_stool stepladder stereo stool stove strainer stuffed_animal suitcase sunglasses
sweater sweatshirt table table_lamp tablecloth tape tape_measure teakettle teapot
teddy_bear telephone television_set thermometer thermostat thumbtack tissue_paper
toaster toaster_oven toilet toilet_tissue toolbox toothbrush toothpaste towel
towel_rack toy trash_can tray trousers tumbler typewriter umbrella underwear vacuum_cleaner
vase vending_machine wall_clock wall_socket wallet wardrobe washbasin water_bottle
water_cooler water_heater wine_bottle wineglass wreath wristlet yoga_mat""".split()

NOT_OBJECTS = frozenset(
    """void objects misc unlabeled furniture appliances otherstructure otherfurniture otherprop
    person object structure airplane bus train boat stop_sign parking_meter horse sheep cow
    elephant bear zebra giraffe garbage_truck electric_chair plow dish_antenna cube pop bead
    cornice wristlet blinder other_shoes""".split()
)

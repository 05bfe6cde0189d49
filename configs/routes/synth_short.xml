<routes>
  <!-- synth_short: written by python tools/make_route_sets.py; format in docs/closed_loop_routes.md -->
  <route id="0" town="Synth101" map_seed="101" vehicles="20" walkers="24">
    <waypoint x="73.076" y="1.750" z="0.000" />
    <waypoint x="128.000" y="1.750" z="0.000" />
    <waypoint x="178.250" y="8.000" z="0.000" />
    <waypoint x="172.000" y="58.250" z="0.000" />
    <waypoint x="164.817" y="58.250" z="0.000" />
    <scenario type="LeadingVehicleBrake" s="70.0" />
    <scenario type="PedestrianCrossing" s="137.0" />
  </route>
  <route id="1" town="Synth102" map_seed="102" vehicles="20" walkers="24">
    <waypoint x="82.153" y="61.750" z="0.000" />
    <waypoint x="121.750" y="52.000" z="0.000" />
    <waypoint x="112.000" y="-1.750" z="0.000" />
    <waypoint x="52.000" y="-1.750" z="0.000" />
    <waypoint x="49.000" y="-1.750" z="0.000" />
    <scenario type="RedLightRunner" s="33.0" />
  </route>
  <route id="2" town="Synth103" map_seed="103" vehicles="20" walkers="24">
    <waypoint x="1.750" y="111.081" z="0.000" />
    <waypoint x="8.000" y="61.750" z="0.000" />
    <waypoint x="61.750" y="52.000" z="0.000" />
    <waypoint x="68.000" y="1.750" z="0.000" />
    <waypoint x="74.958" y="1.750" z="0.000" />
    <scenario type="ObstacleInLane" s="130.0" />
  </route>
  <route id="3" town="Synth104" map_seed="104" vehicles="20" walkers="24">
    <waypoint x="1.750" y="99.813" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="8.000" y="1.750" z="0.000" />
    <waypoint x="58.250" y="8.000" z="0.000" />
    <waypoint x="68.000" y="61.750" z="0.000" />
    <waypoint x="71.000" y="61.750" z="0.000" />
    <scenario type="PedestrianCrossing" s="63.0" />
  </route>
  <route id="4" town="Synth101" map_seed="101" vehicles="20" walkers="24">
    <waypoint x="121.750" y="105.624" z="0.000" />
    <waypoint x="128.000" y="61.750" z="0.000" />
    <waypoint x="178.250" y="68.000" z="0.000" />
    <waypoint x="172.000" y="118.250" z="0.000" />
    <waypoint x="159.354" y="118.250" z="0.000" />
    <scenario type="RedLightRunner" s="41.0" />
    <scenario type="LeadingVehicleBrake" s="131.0" />
  </route>
  <route id="5" town="Synth102" map_seed="102" vehicles="20" walkers="24">
    <waypoint x="10.172" y="181.750" z="0.000" />
    <waypoint x="68.000" y="181.750" z="0.000" />
    <waypoint x="121.750" y="172.000" z="0.000" />
    <waypoint x="121.750" y="165.235" z="0.000" />
    <scenario type="PedestrianCrossing" s="25.0" />
    <scenario type="ObstacleInLane" s="73.0" />
  </route>
  <route id="6" town="Synth103" map_seed="103" vehicles="20" walkers="24">
    <waypoint x="58.250" y="20.606" z="0.000" />
    <waypoint x="52.000" y="58.250" z="0.000" />
    <waypoint x="1.750" y="52.000" z="0.000" />
    <waypoint x="1.750" y="25.830" z="0.000" />
    <scenario type="LeadingVehicleBrake" s="58.0" />
  </route>
  <route id="7" town="Synth104" map_seed="104" vehicles="20" walkers="24">
    <waypoint x="138.747" y="181.750" z="0.000" />
    <waypoint x="181.750" y="172.000" z="0.000" />
    <waypoint x="172.000" y="118.250" z="0.000" />
    <waypoint x="118.250" y="128.000" z="0.000" />
    <waypoint x="112.000" y="178.250" z="0.000" />
    <waypoint x="109.000" y="178.250" z="0.000" />
    <scenario type="ObstacleInLane" s="77.0" />
    <scenario type="RedLightRunner" s="158.0" />
  </route>
  <route id="8" town="Synth101" map_seed="101" vehicles="20" walkers="24">
    <waypoint x="118.250" y="68.178" z="0.000" />
    <waypoint x="128.000" y="121.750" z="0.000" />
    <waypoint x="181.750" y="112.000" z="0.000" />
    <waypoint x="181.750" y="95.136" z="0.000" />
    <scenario type="PedestrianCrossing" s="27.0" />
  </route>
  <route id="9" town="Synth102" map_seed="102" vehicles="20" walkers="24">
    <waypoint x="118.250" y="10.966" z="0.000" />
    <waypoint x="112.000" y="58.250" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="58.250" y="128.000" z="0.000" />
    <waypoint x="58.250" y="132.208" z="0.000" />
    <scenario type="RedLightRunner" s="44.0" />
    <scenario type="LeadingVehicleBrake" s="128.0" />
  </route>
  <route id="10" town="Synth103" map_seed="103" vehicles="20" walkers="24">
    <waypoint x="61.750" y="102.601" z="0.000" />
    <waypoint x="61.750" y="52.000" z="0.000" />
    <waypoint x="52.000" y="-1.750" z="0.000" />
    <waypoint x="-1.750" y="8.000" z="0.000" />
    <waypoint x="-1.750" y="68.000" z="0.000" />
    <waypoint x="-1.750" y="104.375" z="0.000" />
    <scenario type="ObstacleInLane" s="66.0" />
    <scenario type="PedestrianCrossing" s="188.0" />
  </route>
  <route id="11" town="Synth104" map_seed="104" vehicles="20" walkers="24">
    <waypoint x="23.389" y="61.750" z="0.000" />
    <waypoint x="58.250" y="68.000" z="0.000" />
    <waypoint x="52.000" y="118.250" z="0.000" />
    <waypoint x="1.750" y="112.000" z="0.000" />
    <waypoint x="1.750" y="68.380" z="0.000" />
    <scenario type="LeadingVehicleBrake" s="67.0" />
  </route>
</routes>

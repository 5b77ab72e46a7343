<?xml version='1.0' encoding='UTF-8'?>
<!-- shaped_control: the references, x1, x2, x2 - x1, the effort and the diagnostics.
     Series names as PlotJuggler's ROS 2 parsers make them, for an MCAP bag (DataLoad MCAP)
     and for live topics (ROS2 Topic Subscriber) alike: JointState per joint name,
     DiagnosticArray as hardware_id/name/key, other messages field by field. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="shaped_control" containers="1">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.3;0.2;0.25;0.25">
     <DockArea name="positions (m): references, x1, x2">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/reference/raw/points[0]/positions[0]" color="#7f7f7f"/>
       <curve name="/reference/shaped/points[0]/positions[0]" color="#1f77b4"/>
       <curve name="/plant/truth/m1/position" color="#2ca02c"/>
       <curve name="/plant/truth/m2/position" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="x2 - x1 (m): the hidden mode">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="x2 - x1" color="#9467bd"/>
      </plot>
     </DockArea>
     <DockArea name="effort (N)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/plant/effort/m1/effort" color="#ff7f0e"/>
       <curve name="/plant/truth/m1/effort" color="#8c564b"/>
      </plot>
     </DockArea>
     <DockArea name="diagnostics: tracking error (m), saturated fraction">
      <plot mode="TimeSeries" style="Dots" flip_x="false" flip_y="false">
       <range left="0.000000" right="1.000000" top="1.000000" bottom="0.000000"/>
       <limitY/>
       <curve name="/diagnostics/shaped_control/controller: status/tracking_error_m" color="#17becf"/>
       <curve name="/diagnostics/shaped_control/controller: status/saturated_fraction" color="#bcbd22"/>
       <curve name="/diagnostics/shaped_control/plant: status/level" color="#e377c2"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/reference/raw;/reference/shaped;/plant/truth;/plant/effort;/diagnostics"/>
  </plugin>
 </Plugins>
 <previouslyLoaded_Datafiles/>
 <previouslyLoaded_Streamer name="ROS2 Topic Subscriber"/>
 <customMathEquations>
  <snippet name="x2 - x1">
   <global></global>
   <function>return value - v1</function>
   <linked_source>/plant/truth/m2/position</linked_source>
   <additional_sources>
    <v1>/plant/truth/m1/position</v1>
   </additional_sources>
  </snippet>
 </customMathEquations>
 <snippets/>
</root>
